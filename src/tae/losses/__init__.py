"""Training objectives shared by several enhancers."""

# NAT2021-L-test (long-term; UDAT, CVPR 2022): 23 sequences, ~54k frames, 1280x720, 30 fps, all test.
# Layout: NAT2021_test/NAT2021L/{data_seq,anno,att}; att columns as NAT2021.
name: nat2021l
format: nat2021l
root: data/raw/NAT2021
sequences: null  # a list of sequence names to index only those (all when null)

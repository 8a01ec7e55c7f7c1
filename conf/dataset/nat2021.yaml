# NAT2021-test (Ye et al., UDAT, CVPR 2022): 180 sequences, ~141k frames, 1280x720, 30 fps, all test.
# Layout: NAT2021_test/NAT2021/{data_seq/<seq>/000001.jpg, anno/<seq>.txt, att/<seq>.txt}; `root`
# may be the folder holding NAT2021_test/, NAT2021_test/ itself, or NAT2021_test/NAT2021/.
# att columns: ARC BC CM FM FOC IV LAI OV POC SV SOB VC (UDAT issue #8).
name: nat2021
format: nat2021
root: data/raw/NAT2021
sequences: null  # a list of sequence names to index only those (all when null)

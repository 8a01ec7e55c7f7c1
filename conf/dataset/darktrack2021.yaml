# DarkTrack2021 (Ye et al., "Tracker Meets Night", RA-L 2022): 110 night sequences, ~100k frames,
# mixed 1920x1080 / 3840x2160, 30 fps, all test. Layout: data_seq/<seq>/000001.jpg + anno/<seq>.txt,
# directly or under DarkTrack2021/. No attributes are published.
name: darktrack2021
format: darktrack2021
root: data/raw/DarkTrack2021
sequences: null  # a list of sequence names to index only those (all when null)
category_pattern: "^([a-z]+)_\\d+$"  # names are <class>_<n> (car_12 -> car); null for none

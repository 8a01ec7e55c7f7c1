# A pysot-toolkit dataset JSON (video_dir, init_rect, img_names, gt_rect, attr[, absent]) whose
# img_names are relative to `root` (or to root/<image_root>). `json` (relative to `root`, or
# absolute) defaults to the root's only .json file.
name: pysot
format: pysot_json
root: data/raw/pysot
json: null
image_root: ""

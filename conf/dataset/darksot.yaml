# DarkSOT (Fu0511/DarkSOT-Dataset): 268 sequences (192 train / 76 test), 9 classes, 12 attributes.
# Its archive layout is NOT published, so every on-disk fact below is an option: adjust it to the
# extracted archive (docs/reference/benchmarks.md, "DarkSOT"). Patterns are relative to `root`, with
# {seq} (the sequence name), optionally {split} (a split folder) and glob * elsewhere.
name: darksot
format: darksot
root: data/raw/DarkSOT
frames: "data_seq/{seq}"           # e.g. "{seq}/img", "DarkSOT_{split}/{seq}/imgs"
annotation: "anno/{seq}.txt"       # or a list of patterns tried in order
annotation_format: xywh            # xywh | xyxy | darklabel (rows frame,class,id,x,y,w,h)
object_id: null                    # darklabel: the object id to read when a file holds several
first_frame: 0                     # darklabel: number of the first frame (DarkLabel counts from 0)
attributes: null                   # e.g. "att/{seq}.txt": one row of 12 0/1 flags, order below
attribute_names: [ARC, BC, CR, TFD, FOC, IV, LR, OV, POC, SOB, SV, AV]
splits: null                       # e.g. {train: train.txt, test: test.txt} (files relative to root)
categories: null                   # a "sequence,class" file (relative to root) or a mapping
category_pattern: null             # or a regex whose group 1 is the class, e.g. "^([A-Za-z-]+)_?\\d+$"
check_published_counts: true       # warn when split/class counts differ from 192/76 and the table
sequences: null                    # a list of sequence names to index only those (all when null)

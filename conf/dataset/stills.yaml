# stills: OPE sequences made from annotated still night photos (tae.data.stills; docs/reference/stills.md).
# `root` is the folder of still images; the sequences are written under `output` (UAVDark135 layout).
# Default: the 20 real DarkTrack2021 night frames of ../shared/data/night_frames (not in the repository).
name: stills
format: stills
root: ../shared/data/night_frames
annotation_format: csv        # csv (file,x,y,w,h[,class][,width,height]) | exdark (per-image bbGt files)
images: .                     # image folder, relative to root (ExDark: ExDark)
annotations: boxes.csv        # CSV file or annotation folder, relative to root (ExDark: ExDark_Annno)
object: largest               # exdark: which object per image: largest | first | a class (largest of it)
category_pattern: "^DJI_\\d+_([a-z]+)_\\d+$"   # class from the sequence name when the annotations have none
output: data/stills/${.preset}
preset: default               # tiny | default (60 frames, 640x360) | large (150 frames, 1280x720)
seed: 0
n_jobs: 2

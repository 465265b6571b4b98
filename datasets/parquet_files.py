"""The file names of the Parquet encoding of a sequence, apart from its reader and writer: telling
the encodings apart (and reading PCD sequences) needs no pyarrow, a tenth of a second to import."""

FRAMES = "frames.parquet"
POSES = "poses.parquet"
LABELS = "labels.parquet"
GT_CLOUD = "gt_cloud.parquet"
RAW_MAP = "raw_map.parquet"
PARQUET_FILES = (FRAMES, POSES, LABELS, GT_CLOUD, RAW_MAP)

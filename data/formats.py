"""The shard formats a dataset may hold: each one's folder and file suffix."""

FORMATS = {"parquet": ("parquet", ".parquet"), "mcap": ("mcap", ".mcap")}

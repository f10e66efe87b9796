"""Random-policy collection of transitions into Parquet and MCAP shards: ``python -m collect``."""

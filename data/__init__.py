"""The transition schema, Parquet and MCAP shards, the dataset card, the torch Dataset and DataModule."""

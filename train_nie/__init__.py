"""Supervised pretraining of the NIE on collected shards: ``python -m train_nie``."""

"""Transition schema, shard readers/writers, torch Dataset and Lightning DataModule (planned, issue 3)."""

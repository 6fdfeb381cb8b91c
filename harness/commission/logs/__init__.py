"""A robot's logs: recording.csv as the harness writes and reads it (recording.py), and any log's
layout, presets and readers (recording_layout.py)."""

"""The recorder: demonstrations from a running robot into a LeRobotDataset v3 folder."""

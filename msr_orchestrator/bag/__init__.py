"""rosbag2-style MCAP bags: the writer the recorder uses and the reader every tool uses."""

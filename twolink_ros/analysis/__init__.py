"""
Analysis of a run, offline or recorded: the paper's figures, tables and comparisons.

Nothing here imports rclpy: bags are read with ``rosbags``, whose typestore decodes CDR
without ROS, and figures are drawn with matplotlib's object API on the Agg canvas (no
pyplot, no global backend state).

- ``paper``: the numbers the paper reports (section 4) and the comparison of a run.
- ``bag_series``: a rosbag2 bag written by the graph -> ``SimResult``.
- ``plots``: Figs. 5-11 of the paper and the controller comparison figure.
- ``report``: one run's report folder (``twolink report``, ``sim --out``, ``run``).
- ``compare``: controllers side by side (``twolink compare``, ``twolink run``).
- ``tables``: Markdown tables, the CSV time series, output folders.
"""

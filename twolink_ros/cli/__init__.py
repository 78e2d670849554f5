"""The ``twolink`` user command: offline simulation, graph runs, bags and reports."""

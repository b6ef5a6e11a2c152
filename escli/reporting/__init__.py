"""`es report`: the paper's Table 1 (MuJoCo sample complexity against TRPO) and Table 2 (Atari
scores) from the runs below a results directory, with learning curves, and Humanoid's time to a
score against the paper's section 4.3 where a run is on Humanoid-v5.

    runs     reading run directories (`load_run`, one reader), grouping, Figure 2's sets
    tables   the tables as numbers (mean curves, crossings, seeds reaching, Atari scores,
             Humanoid's time to a score)
    text     the tables as text, formatted last (`Table`, markdown, CSV)
    figures  curves, Table 1's grid, Figure 2 (matplotlib, Agg, chosen once)
    videos   `--videos`: a GIF per group through `es evaluate`'s path
    build    `build`: everything above into a report directory, with index.md
    paper    the paper's reference data (data/table3.csv, data/table2.csv, Humanoid's times)
"""

from escli.reporting.build import Report, Tables, build
from escli.reporting.figures import curve_stem
from escli.reporting.runs import Run, find_runs, frame_skip_sets, load_run

__all__ = ["Report", "Run", "Tables", "build", "curve_stem", "find_runs", "frame_skip_sets",
           "load_run"]

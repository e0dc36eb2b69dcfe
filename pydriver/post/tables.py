"""Tables of runs grouped by a setting, one row a seed, with each group's mean and spread."""

import warnings

import numpy as np


def seed_table(groups, columns, label="", label_width=10, width=10):
    """Print `groups` ({label: [(seed, values), ...]}) under `columns`: a row per
    seed, then the group's mean and spread (max - min) over its seeds, NaN
    ignored.  Returns {label: (mean, spread)}."""
    print(f"{label:>{label_width}} {'seed':>5} " + " ".join(f"{h:>{width}}" for h in columns))
    stats = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)    # a column that is NaN in every seed
        for name, rows in groups.items():
            for seed, v in rows:
                print(f"{name:>{label_width}} {seed:>5} " + " ".join(f"{x:>{width}.4g}" for x in v))
            arr = np.array([v for _, v in rows], float)
            mean, spread = np.nanmean(arr, 0), np.nanmax(arr, 0) - np.nanmin(arr, 0)
            stats[name] = (mean, spread)
            print(f"{name:>{label_width}} {'mean':>5} " + " ".join(f"{x:>{width}.4g}" for x in mean))
            print(f"{name:>{label_width}} {'sprd':>5} "
                  + " ".join(f"{x:>{width}.4g}" for x in spread))
    return stats

"""The paper's published figures (Tables 1-4), for side-by-side printing.

Each row: (RMS joint 1 error [rad], RMS joint 2 error [rad], RMS contour error [m]). The paper
labels the last row "CCC NTSMC"; its text (eq 42) makes it the cross-coupled ANTSMC.
"""

TABLE1_RAW = {
    "pid": (0.0461, 0.0826, 0.0076),
    "ntsmc": (0.0467, 0.0715, 0.0051),
    "antsmc": (0.0387, 0.0651, 0.0044),
    "ccc_antsmc": (0.0297, 0.0482, 0.0029),
}
TABLE2_PARABOLIC = {
    "pid": (0.0353, 0.0585, 0.0045),
    "ntsmc": (0.0276, 0.0289, 0.0024),
    "antsmc": (0.0223, 0.0269, 0.0023),
    "ccc_antsmc": (0.0145, 0.0138, 0.0011),
}
TABLE3_EXPERIMENT_RAW = {
    "pid": (0.0415, 0.0439, 0.0062),
    "antsmc": (0.0304, 0.0431, 0.0053),
    "ccc_antsmc": (0.0250, 0.0269, 0.0028),
}
TABLE4_EXPERIMENT_PARABOLIC = {
    "pid": (0.0232, 0.0452, 0.0046),
    "antsmc": (0.0215, 0.0335, 0.0041),
    "ccc_antsmc": (0.0224, 0.0101, 0.0019),
}
PAPER_TABLES = {
    "simulation": {
        "raw": ("Table 1", TABLE1_RAW),
        "parabolic": ("Table 2", TABLE2_PARABOLIC),
    },
    "experiment": {
        "raw": ("Table 3", TABLE3_EXPERIMENT_RAW),
        "parabolic": ("Table 4", TABLE4_EXPERIMENT_PARABOLIC),
    },
}
"""Keyed by which of the paper's studies a run is compared with, then by path."""

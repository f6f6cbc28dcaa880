"""The paper's printed numbers: Table I (Carloni et al., ACC 2007), ke [N/mm] -> (x1d [mm],
v* [mm/s], kf, x0 Hc [mm], x0 discontinuous [mm]), as printed (kf = 16 at ke = 10 is a
misprint: the text uses 40)."""

PAPER = {  # Table I of the paper: ke -> (x1d, v*, kf, x0 Hc, x0 discontinuous)
    1: (14.5581, 16.1757, 430, -4.526, -0.6), 5: (4.1208, 9.8115, 80, -4.13, -0.1),
    10: (1.5843, 4.4007, 16, -2.44, -0.08), 20: (0.4530, 1.3727, 20, -0.83, -0.06),
    50: (0.0736, 0.2360, 8, -0.32, -0.055), 100: (0.0182, 0.0596, 4, -0.11, -0.051),
    200: (0.0045, 0.0149, 2, -0.05, -0.03), 500: (0.0007, 0.0024, 0.8, -0.03, -0.02),
}

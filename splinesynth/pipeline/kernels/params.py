"""The layout of the cost kernels' ``params`` vector and of their ``terms`` output (one place, so
the curve and surface kernels and the code that builds their inputs agree).

params: K1..K5 (PAPER section 3), tolerance t, depth (1: ``inside = "depth"``), chord (the
length C_l is measured from; a surface: the area of its bilinear patch), curvature_max (0:
minimize), N (samples; rows past N are guard samples, C_o only), and for surfaces the control
points along v (0 for a curve: the vector may stop before it), the samples along v, the order
along v.
terms: total, obstacle, length (a surface: area), parametric, curvature."""

(
    PARAM_K1,
    PARAM_K2,
    PARAM_K3,
    PARAM_K4,
    PARAM_K5,
    PARAM_TOL,
    PARAM_DEPTH,
    PARAM_CHORD,
    PARAM_KAPPA_MAX,
    PARAM_SAMPLES,
    PARAM_NET_V,
    PARAM_SAMPLES_V,
    PARAM_ORDER_V,
) = range(13)
TERM_TOTAL, TERM_OBSTACLE, TERM_LENGTH, TERM_PARAMETRIC, TERM_CURVATURE = range(5)

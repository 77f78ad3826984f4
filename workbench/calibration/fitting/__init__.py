"""The analyses of designed experiments, by idea; their public face is ``workbench.calibration.analysis``.

``ols`` (input checks, the OLS fit, ANOVA rows), ``screening`` (main effects), ``surface`` (quadratic
response surface), ``figures`` (their matplotlib figures).
"""

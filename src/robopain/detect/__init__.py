"""Self-supervised perturbation detection (thesis chapter 3): pain without ground truth.

A dynamics model learns ``s_{t+1} = f(s_t, a_t)`` from safe transitions
(:mod:`robopain.data.transitions`); a belief over its prediction and a model of the
body's own noise (:mod:`.belief`, :mod:`.noise`) let the :class:`~.detector.PerturbationDetector`
flag the transitions the body cannot explain. Its threshold is chosen without ground
truth (:mod:`.calibration`); ground truth only grades it (:mod:`.evaluation`).
"""

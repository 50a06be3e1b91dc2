"""Layer 5, after the flight: the replay of a flown log against the subject's track
(:mod:`~uavcine.postflight.replay`: alignment, one frame, the stretches), how to replay
(``replay_options``), one stretch judged through the closed loop (``replay_judge``), its inputs
(``replay_grid``, ``replay_altitude``, ``replay_pointing``, ``replay_uncertainty``), its checks
and labels (``replay_checks``, ``replay_motion``, ``replay_why``, ``replay_tracker``), the
governed zoom schedule (``replay_govern``, over :mod:`uavcine.governing`) and the files it
writes (``replay_output``). Imports layers 0-4."""

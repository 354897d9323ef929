"""LQG/LTR design toolchain (Milliken 1984, chapters 3-5): design, analysis, records, plots, CLI.

No ROS import.  Modules: :mod:`.ltr` (augmentation, Riccati design),
:mod:`.analysis` (singular values, zeros, MIMO margins), :mod:`.closed_loop`
(linear step responses, continuous and discrete), :mod:`.records` (YAML design
records), :mod:`.plots` (thesis figures), :mod:`.cli` (``sub-design``).
"""

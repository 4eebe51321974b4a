"""The applications on top of the library: the command line (:mod:`.cli`), the benchmarks
(:mod:`.bench`), the reproduction of the paper's experiment (:mod:`.experiments`) and the
default motions they run (:mod:`.motions`). No library module imports them."""

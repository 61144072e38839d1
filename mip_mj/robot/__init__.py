"""The robot: Table 1's parameters (:mod:`.params`), every number the paper prints
(:mod:`.paper`), the names of its state and inputs (:mod:`.state`), the linear model of
eqs. 19–28 (:mod:`.linear`), the MuJoCo robot compiled from ``models/mip.xml`` and its state
map (:mod:`.plant`, :mod:`.plant_kernel`), and how closely the two agree (:mod:`.fidelity`)."""

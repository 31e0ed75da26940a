"""steering: the application layer of hpsnet for hydraulic power steering and the thesis.

What is specific to steering, or to the thesis *An Investigation of the Dynamic
Characteristics of Hydraulic Power Steering Systems*, lives here; the core (``hpsnet``)
never names this package -- it finds it through the ``hpsnet.plugins`` entry point
(:mod:`hpsnet.steering.plugin`):

* :mod:`hpsnet.steering.thesis`    -- the thesis's coupled form J(λ) of eq 5.32 (``--form thesis``);
* :mod:`hpsnet.steering.valve`     -- the quasi-static valve characteristic (``hpsnet valve``, Fig 4.15)
  and the valve signals it reports;
* :mod:`hpsnet.steering.stability` -- the stability map over the valve twist (``hpsnet stability``);
* :mod:`hpsnet.steering.baselines` -- the hand-written baselines ``hpsnet bench`` compares against;
* :mod:`hpsnet.steering.cli`       -- the subcommands ``valve``, ``stability``, ``coupling`` and the
  thesis form's options.
"""

description: LQG/LTR designs from linearizations of sub_sim.plant.NonlinearPlant,
  with integral action (PI corner per design, sub_autopilot.design.pipeline.INTEGRATOR_SCHEDULE)
  and the turn feedforward measured on the same plant
records:
- plant_05kt.yaml
- plant_06kt.yaml
- plant_07kt.yaml
- plant_07p5kt.yaml
- plant_08kt.yaml
- plant_09kt.yaml
- plant_10kt.yaml
- plant_12p5kt.yaml
- plant_15kt.yaml
- plant_17p5kt.yaml
- plant_20kt.yaml
- plant_25kt.yaml
- plant_30kt.yaml

description: >-
  Wave-1 LQG/LTR designs from linearizations of sub_sim.plant.NonlinearPlant, without integral
  action or feedforward (sub-design schedule --from plant --no-integral --prefix plant_noint).
  Kept for the before/after tables of docs/design.md and docs/analysis.md (--schedule plant-noint).
records:
- plant_noint_05kt.yaml
- plant_noint_06kt.yaml
- plant_noint_07kt.yaml
- plant_noint_07p5kt.yaml
- plant_noint_08kt.yaml
- plant_noint_09kt.yaml
- plant_noint_10kt.yaml
- plant_noint_12p5kt.yaml
- plant_noint_15kt.yaml
- plant_noint_17p5kt.yaml
- plant_noint_20kt.yaml
- plant_noint_25kt.yaml
- plant_noint_30kt.yaml

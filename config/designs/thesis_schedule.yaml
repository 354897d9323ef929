description: Milliken (1984) designs from the corrected thesis models
records:
- thesis_05kt.yaml
- thesis_10kt.yaml
- thesis_20kt.yaml

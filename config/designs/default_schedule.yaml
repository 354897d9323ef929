description: "Default schedule loaded by the controller: the thesis designs (5, 10, 20 kt) until the plant-matched schedule replaces them"
records:
- thesis_05kt.yaml
- thesis_10kt.yaml
- thesis_20kt.yaml

# Description of one run, so that the data carries it through any conversion of the bag.
# Published once per run on /sub/run_info, latched (reliable, transient_local, depth 1);
# the recorder writes it into the bag before the run's first message.
std_msgs/Header header   # stamp = start of the run (first recorded message); frame_id empty
string scenario          # scenario name (config/scenarios/NAME.yaml) or path; empty if none
float64 speed            # initial (ordered) speed, m/s
string parameters        # YAML: the parameters the nodes run with, {node: {name: value}}
string git_revision      # commit of the sources, "-dirty" with uncommitted changes; "unknown"

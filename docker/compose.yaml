# Placeholder services of the planner and the exoskeleton controller bridge.
# The ROS nodes come in a later issue; until then both run `exo-predict model`.
#   docker compose -f docker/compose.yaml up --build
name: exo-motion-predictor

x-exo: &exo
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: exo-motion-predictor:dev
  # DDS discovery between the containers needs a shared network; host
  # networking keeps it simple on one machine. Pick your own domain.
  network_mode: host
  ipc: host
  environment:
    ROS_DOMAIN_ID: "42"
    ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
    RMW_IMPLEMENTATION: rmw_fastrtps_cpp

services:
  planner:
    <<: *exo
    command: ["exo-predict", "model", "--urdf", "build/human.urdf"]
  controller:
    <<: *exo
    depends_on: [planner]
    command: ["exo-predict", "model", "--urdf", "build/human.urdf"]

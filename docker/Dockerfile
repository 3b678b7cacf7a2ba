# The workspace on the official ROS 2 Jazzy image (Ubuntu 24.04, Python 3.12),
# built against the system ROS in /opt/ros/jazzy instead of the PyPI ROS
# wheels. Build from the repository root:
#   docker build -f docker/Dockerfile -t exo-motion-predictor .
#   docker run --rm exo-motion-predictor                       # the node suite (exo-suite)
#   docker run --rm exo-motion-predictor exo-suite --demo      # plan + play a lift, then exit
#   docker run --rm exo-motion-predictor ros2 launch exo_motion_predictor exo_suite.launch.py
#   docker run --rm exo-motion-predictor scripts/test.sh -m "not slow"
FROM ros:jazzy

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
ENV DEBIAN_FRONTEND=noninteractive

# What scripts/setup.sh needs beyond the image: venv, headers, compilers,
# cmake, colcon; and Pinocchio, which in this mode comes from the ROS apt
# repository (see requirements-system-ros.txt).
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        python3-venv python3-dev python3-pip build-essential cmake \
        python3-colcon-common-extensions ros-jazzy-pinocchio \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /exo
COPY . .

# The same set-up as on a bare machine, in system-ROS mode: a venv with
# --system-site-packages and the pinned non-ROS packages of requirements.txt
# (ROS, colcon and NumPy come from the image), then colcon build of ros2_ws.
ENV EXO_USE_SYSTEM_ROS=1 \
    EXO_SYSTEM_ROS_DIR=/opt/ros/jazzy \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
RUN scripts/setup.sh

# scripts/run.sh sources /opt/ros/jazzy, activates .venv and sources
# ros2_ws/install/local_setup.bash, then runs the command.
ENTRYPOINT ["/exo/scripts/run.sh"]
# The image has the system ROS: `ros2 launch exo_motion_predictor exo_suite.launch.py` works too.
STOPSIGNAL SIGINT
CMD ["exo-suite"]

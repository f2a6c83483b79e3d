# intuphys on a real ROS 2 Jazzy install (Ubuntu 24.04, the ros:jazzy image):
# the same workspace, built with rosdep + colcon, with the ros2 CLI, launch and
# rosbag2 available.
#
#   docker build -f docker/Dockerfile -t intuphys .
#   docker run --rm -it intuphys ros2 launch intuphys_agent intuphys.launch.py
FROM ros:jazzy

SHELL ["/bin/bash", "-c"]
ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
    PIP_BREAK_SYSTEM_PACKAGES=1

RUN apt-get update && apt-get install -y --no-install-recommends \
      python3-pip ros-jazzy-rosbag2-storage-mcap \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /ws
COPY ros_ws/src src
# rosdep resolves every <depend> of the three package.xml files (rclpy, the
# message packages, launch, numpy, yaml, matplotlib, tqdm, and pybullet from pip
# through its key python3-pybullet-pip: hence PIP_BREAK_SYSTEM_PACKAGES).
RUN apt-get update && rosdep update --rosdistro jazzy \
    && rosdep install --from-paths src --ignore-src -y --rosdistro jazzy \
    && rm -rf /var/lib/apt/lists/*
# Python packages without a reliable rosdep key (package.xml says which):
# torch and the MCAP readers; and pybullet pinned to the tested 3.2.7 (rosdep's
# key installs the latest). (PyPI's torch wheel is a CUDA build; point pip at
# PyTorch's CPU wheel index for a smaller image.)
RUN pip3 install --no-cache-dir torch==2.13.0 \
    && pip3 install --no-cache-dir pybullet==3.2.7 mcap==1.6.0 mcap-ros2-support==0.6.0 rosbags==0.11.9 tqdm \
       foxglove-sdk==0.30.3 tensorboard==2.21.0 ray==2.61.0
RUN source /opt/ros/jazzy/setup.bash && colcon build --symlink-install
RUN echo "source /ws/install/setup.bash" >> /root/.bashrc
CMD ["bash", "-lc", "source /ws/install/setup.bash && ros2 launch intuphys_agent intuphys.launch.py"]

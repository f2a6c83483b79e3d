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
# message packages, numpy, yaml, matplotlib, tqdm).
RUN apt-get update && rosdep update --rosdistro jazzy \
    && rosdep install --from-paths src --ignore-src -y --rosdistro jazzy \
    && rm -rf /var/lib/apt/lists/*
# Python packages without a reliable rosdep key (package.xml says which):
# torch, pybullet and the MCAP readers. (PyPI's torch wheel is a CUDA build;
# point pip at PyTorch's CPU wheel index for a smaller image.)
RUN pip3 install --no-cache-dir torch==2.13.0 \
    && pip3 install --no-cache-dir pybullet==3.2.7 mcap==1.6.0 mcap-ros2-support==0.6.0 rosbags==0.11.9 tqdm
RUN source /opt/ros/jazzy/setup.bash && colcon build --symlink-install
RUN echo "source /ws/install/setup.bash" >> /root/.bashrc
CMD ["bash", "-lc", "source /ws/install/setup.bash && ros2 launch intuphys_agent intuphys.launch.py"]

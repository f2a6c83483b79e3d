from glob import glob

from setuptools import find_packages, setup

package_name = "intuphys_agent"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.json") + glob("config/*.rviz")),
        ("share/" + package_name + "/config/presets", glob("config/presets/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="intuphys maintainers",
    maintainer_email="maintainers@intuphys.org",
    description="Learning agent of intuphys",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "recorder = intuphys_agent.nodes.recorder:main",
            "foxglove = intuphys_agent.nodes.foxglove:main",
            "predictor = intuphys_agent.nodes.predictor:main",
            "motivator = intuphys_agent.nodes.motivator:main",
            "actor = intuphys_agent.nodes.actor:main",
            "graph = intuphys_agent.nodes.composed:main",
            "experiment = intuphys_agent.experiment.cli:main",
            "train_offline = intuphys_agent.offline.cli:main",
        ],
    },
)

"""launch_ros/substitutions/: FindPackageShare and ExecutableInPackage, both through the
ament index (ament_index_python), as the real ones."""
from __future__ import annotations

import os

from launch.substitution import Substitution
from launch.substitutions import SubstitutionFailure
from launch.utilities import normalize_to_list_of_substitutions, perform_substitutions


class FindPackage(Substitution):
    def __init__(self, package):
        self.package = normalize_to_list_of_substitutions(package)

    def find(self, package_name: str) -> str:
        raise NotImplementedError

    def perform(self, context) -> str:
        return self.find(perform_substitutions(context, self.package))


class FindPackagePrefix(FindPackage):
    def find(self, package_name: str) -> str:
        from ament_index_python.packages import get_package_prefix

        return get_package_prefix(package_name)


class FindPackageShare(FindPackage):
    def find(self, package_name: str) -> str:
        from ament_index_python.packages import get_package_share_directory

        return get_package_share_directory(package_name)


class ExecutableInPackage(FindPackagePrefix):
    """executable_in_package.py: <prefix of package>/lib/<package>/<executable>, which must exist."""

    def __init__(self, executable, package):
        super().__init__(package)
        self.executable = normalize_to_list_of_substitutions(executable)

    def perform(self, context) -> str:
        package = perform_substitutions(context, self.package)
        executable = perform_substitutions(context, self.executable)
        path = os.path.join(self.find(package), "lib", package, executable)
        if not os.path.isfile(path):
            raise SubstitutionFailure(f"executable '{executable}' not found on the libexec directory "
                                      f"'{os.path.dirname(path)}'")
        return path

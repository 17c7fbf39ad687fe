# `colcon build` from the repository root finds both packages: the Python package here
# (package.xml, ament_python) and the messages in msg_schemas/ (colcon stops looking below a
# directory that is a package, so msg_schemas/ is named as a base path of its own).
build:
  base-paths: [".", "msg_schemas"]
list:
  base-paths: [".", "msg_schemas"]
test:
  base-paths: [".", "msg_schemas"]

# rosdep keys pedirl_ros needs that rosdistro's rosdep database does not have (checked 2026-08). Add them to
# your rosdep sources once, then `rosdep install --from-paths src --ignore-src -y` installs everything:
#   echo "yaml file://$PWD/src/pedirl_ros/rosdep/pedirl_ros.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-pedirl_ros.list
#   rosdep update
python3-lz4:
  debian: [python3-lz4]
  ubuntu: [python3-lz4]
  fedora: [python3-lz4]
  osx:
    pip:
      packages: [lz4]
python3-zstandard:
  debian: [python3-zstandard]
  ubuntu: [python3-zstandard]
  fedora: [python3-zstandard]
  osx:
    pip:
      packages: [zstandard]
python3-starlette:
  debian: [python3-starlette]
  ubuntu: [python3-starlette]
  osx:
    pip:
      packages: [starlette]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
  fedora:
    pip:
      packages: [mcap]
  osx:
    pip:
      packages: [mcap]
python3-playwright-pip:
  debian:
    pip:
      packages: [playwright]
  ubuntu:
    pip:
      packages: [playwright]
  osx:
    pip:
      packages: [playwright]

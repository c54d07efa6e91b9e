#!/bin/sh
# Installs the external DEM engines granflow can drive (issue 10): LAMMPS (GRANULAR package), LIGGGHTS 3.8 and
# Open MPI, from the Debian 12 packages. Run as root (or with sudo). Afterwards `lmp` and `liggghts` are on PATH.
set -eu
SUDO=""
if [ "$(id -u)" != "0" ]; then SUDO="sudo"; fi
$SUDO apt-get update
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y lammps liggghts openmpi-bin
lmp -h | head -3
command -v liggghts
command -v mpirun

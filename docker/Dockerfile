# The stage cell in a container, for users who prefer one to a local venv.
# Not exercised by CI (no Docker engine runs there); it only runs the README's
# own commands on a Debian-based CPython 3.11 image.
#
#   docker build -f docker/Dockerfile -t stage-cell .
#   docker run --rm stage-cell              # make demo
#   docker run --rm stage-cell make test
FROM python:3.11-bookworm

# What the Makefile cannot install itself: CMake and the C/C++ compilers for the
# stage_interfaces build (the Python 3.11 headers come with the image).
RUN apt-get update \
    && apt-get install -y --no-install-recommends cmake gcc g++ make \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /stage_cell
COPY . .
# Bootstrap once at build time so `docker run` starts at once.
RUN make setup

CMD ["make", "demo"]

# ffsr-cosim image: builds the project on Debian 12 and keeps only what the processes need.
#
#   docker build -f docker/Dockerfile -t localhost/ffsr-cosim:latest .
#   podman build -f docker/Dockerfile -t localhost/ffsr-cosim:latest --network host .
#
# BASE is any Debian 12 (bookworm) image: the registry's debian:bookworm-slim by default, or a
# local one made by debootstrap where no registry is reachable (scripts/container_image.sh).
# The build context is the project root; only the folders listed below are read, so build
# folders, results and the container cache next to them are never sent or copied.
ARG BASE=docker.io/library/debian:bookworm-slim

# ---- build stage: compiler, headers, the project's Debian packages ----
FROM ${BASE} AS build
ENV DEBIAN_FRONTEND=noninteractive
# The shared libraries the base already has (the runtime stage starts from the same base).
RUN find /usr/lib /lib -name 'lib*.so*' -printf '%f\n' 2>/dev/null | sort -u > /tmp/base-libs.txt
# What a run needs to build, from the same list as `bash scripts/setup.sh` installs on a host.
COPY scripts/packages-run.txt /tmp/
RUN apt-get update \
 && apt-get install -y --no-install-recommends $(sed -e 's/#.*//' /tmp/packages-run.txt) \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /opt/ffsr
# The sources, folder by folder (a new top-level source folder must be added here).
COPY CMakeLists.txt ./
COPY idl idl
COPY common common
COPY plant_server plant_server
COPY controller_clients controller_clients
COPY orchestrator orchestrator
# CMake copies the overview and sweep plotters beside the programs (the image has no matplotlib:
# a run or a sweep in it says so, or takes --no-plot).
COPY scripts/overview_plot.py scripts/sweep_plots.py scripts/
# The version (`ffsr --version`, run.json): the image has no .git, so the host gives it
# (scripts/container_image.sh passes git describe; "unknown" otherwise).
COPY scripts/version.cmake scripts/version.cmake
ARG FFSR_VERSION=unknown
ENV FFSR_VERSION=${FFSR_VERSION}
# Only the four programs; the test suite runs on the host.
RUN cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DFFSR_BUILD_TESTS=OFF >/dev/null \
 && cmake --build build -j"$(nproc)" --target ffsr ffsr-plant ffsr-controller ffsr-orchestrator
# The runtime libraries: every shared library the programs load that the base lacks (Simbody,
# LAPACK/BLAS, Cyclone DDS and iceoryx, spdlog, fmt, OpenSSL, ...), copied from the very
# packages they were linked against. Installing libsimbody3.7 with apt instead would bring
# Mesa, LLVM and X11 for Simbody's visualizer (about 400 MB more).
RUN mkdir -p /opt/ffsr/lib \
 && ldd build/bin/ffsr build/bin/ffsr-plant build/bin/ffsr-controller build/bin/ffsr-orchestrator \
    | awk '$2 == "=>" && $3 ~ /^\// {print $1, $3}' | sort -u \
    | while read -r name path; do \
        grep -qxF "$name" /tmp/base-libs.txt || cp -L "$path" "/opt/ffsr/lib/$name"; \
      done \
 && ls /opt/ffsr/lib

# ---- runtime stage: the base, the runtime libraries, build/bin and configs only ----
FROM ${BASE}
WORKDIR /opt/ffsr
COPY --from=build /opt/ffsr/lib/ lib/
# Same paths as in the build stage: the programs find configs/dds/localhost.xml where
# they were built to look for it.
COPY --from=build /opt/ffsr/build/bin/ffsr /opt/ffsr/build/bin/ffsr-plant /opt/ffsr/build/bin/ffsr-controller \
     /opt/ffsr/build/bin/ffsr-orchestrator /opt/ffsr/build/bin/
COPY configs configs
COPY docker/entrypoint.sh docker/cyclonedds.xml docker/
# Register lib/ with the loader, and fail the build if a program still misses a library.
RUN echo /opt/ffsr/lib > /etc/ld.so.conf.d/ffsr.conf && ldconfig \
 && ! ldd build/bin/* | grep 'not found'
ENV PATH=/opt/ffsr/build/bin:$PATH \
    CYCLONEDDS_URI=file:///tmp/ffsr-cyclonedds.xml
# entrypoint.sh writes /tmp/ffsr-cyclonedds.xml: the peer list of FFSR_PEERS (one container
# per process, docker/compose.yaml), or the localhost-only configuration (all processes in
# this one container, e.g. `ffsr run`).
ENTRYPOINT ["/opt/ffsr/docker/entrypoint.sh"]
CMD ["ffsr", "run", "configs/pd_reach.json", "--out", "/results/pd_reach", "--no-plot"]

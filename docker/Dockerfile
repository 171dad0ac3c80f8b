# One image for both processes: the simulator (python -m sitl) and the autopilot (python -m autopilot).
# Build from the repository root:  docker build -f docker/Dockerfile -t auv-sitl .
FROM python:3.11-slim

# Dependencies first, in their own layer: editing the code does not reinstall numpy and friends.
WORKDIR /opt/auv-sitl
COPY pyproject.toml README.md LICENSE ./
RUN python -c 'import tomllib; print("\n".join(tomllib.load(open("pyproject.toml", "rb"))["project"]["dependencies"]))' \
        > /tmp/requirements.txt \
    && pip install --no-cache-dir -r /tmp/requirements.txt

# Then the project itself (no dependency resolution left to do).
COPY sitl ./sitl
COPY autopilot ./autopilot
COPY auvlink ./auvlink
COPY missions ./missions
RUN pip install --no-cache-dir --no-deps . \
    && useradd --create-home --uid 1000 auv \
    && mkdir -p /logs && chown auv:auv /logs

USER auv
# numba compiles the physics kernels at their first call and keeps them in a cache; site-packages
# is not the auv user's to write, so without a cache made here every new container would compile
# them again (12-18 s of CPU before the first step). Made once, at build time, in the image: a
# closed-loop mission (the simulator's kernels; a smoke test of the image too) and an open loop
# (the trajectory kernel). The stored fin-table and waterline results land in ~/.cache/auv-sitl.
ENV NUMBA_CACHE_DIR=/home/auv/.cache/numba
RUN cd /tmp \
    && auv-sitl run quick_dive_turn --gcs none --no-progress --log /tmp/warm.mcap > /dev/null \
    && auv-sitl openloop fig8_openloop_500s --duration 10 --out /tmp/warm.csv > /dev/null \
    && rm -f /tmp/warm.*
# the simulator's HIL port and the autopilot's ground-control port
EXPOSE 4560/udp 14551/udp
CMD ["auv-sitl", "--help"]

# One image for both processes: the simulator (auv-sitl sim) and the autopilot (python -m autopilot).
# Build from the repository root:  docker build -f docker/Dockerfile -t auv-sitl .
FROM python:3.11-slim
WORKDIR /opt/auv-sitl
COPY pyproject.toml README.md ./
COPY sitl ./sitl
COPY autopilot ./autopilot
COPY missions ./missions
RUN pip install --no-cache-dir . && mkdir -p /logs
# the simulator's HIL port and the autopilot's ground-control port
EXPOSE 4560/udp 14551/udp
CMD ["auv-sitl", "--help"]

# Simulator and autopilot as two services, in real time, with the autopilot's ground-control
# link published on the host's UDP 14550 (QGroundControl, MAVProxy: listen with udpin:0.0.0.0:14550
# or connect to udpout:127.0.0.1:14550).
#   docker compose -f docker/compose.yaml up --build
# Logs land in ./logs on the host. Inside the compose network the services bind to all interfaces
# of their container (an explicit choice: loopback would be unreachable from the other container).
name: auv-sitl
services:
  sim:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    command: ["python", "-m", "sitl", "--hil", "udp:0.0.0.0:4560", "--realtime", "--duration", "3600",
              "--connect-timeout", "120", "--log", "/logs/compose_run.mcap"]
    volumes:
      - ../logs:/logs
  autopilot:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    depends_on: [sim]
    command: ["python", "-m", "autopilot", "--hil", "udp:sim:4560", "--mission", "missions/quick_dive_turn.csv",
              "--auto-arm", "--max-rpm", "2200", "--fin-max-deg", "15",
              "--gcs", "udpin:0.0.0.0:14550"]
    ports:
      - "127.0.0.1:14550:14550/udp"

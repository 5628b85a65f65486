# antnav as containers: one service per process plus a Zenoh router (eclipse/zenoh).
#   docker compose up --build        # runs the default scenario, records to ./recordings
# The deployment tests/integration/test_netns.py runs on network namespaces, as
# containers: every antnav service is a Zenoh client of the router (--mode client
# --connect tcp/zenoh-router:7447), in namespace "antnav", so all traffic goes through
# the router.  The router listens inside the compose network and is published on
# loopback only.  Keep the router image on the major version of eclipse-zenoh that
# the antnav image installs (tests/test_compose.py checks it against the venv's).
x-antnav-service: &antnav-service
  build: .
  image: antnav:latest
  depends_on: [zenoh-router]
  restart: on-failure

services:
  zenoh-router:
    image: eclipse/zenoh:1.0.0
    command: ["--listen", "tcp/0.0.0.0:7447", "--no-multicast-scouting"]
    ports:
      - "127.0.0.1:7447:7447"

  map_server:
    <<: *antnav-service
    command: ["services.map_server", "--scenario", "paper-20x20-dynamic",
              "--mode", "client", "--connect", "tcp/zenoh-router:7447", "--namespace", "antnav"]

  global_planner:
    <<: *antnav-service
    command: ["services.global_planner",
              "--mode", "client", "--connect", "tcp/zenoh-router:7447", "--namespace", "antnav"]

  local_planner:
    <<: *antnav-service
    command: ["services.local_planner", "--scenario", "paper-20x20-dynamic", "--planner", "improved",
              "--mode", "client", "--connect", "tcp/zenoh-router:7447", "--namespace", "antnav"]

  simulator:
    <<: *antnav-service
    restart: "no"
    command: ["services.simulator", "--scenario", "paper-20x20-dynamic", "--lockstep", "--until-done",
              "--mode", "client", "--connect", "tcp/zenoh-router:7447", "--namespace", "antnav"]

  recorder:
    <<: *antnav-service
    command: ["services.recorder", "--output", "/recordings/compose-run.mcap",
              "--mode", "client", "--connect", "tcp/zenoh-router:7447", "--namespace", "antnav"]
    volumes:
      - ./recordings:/recordings

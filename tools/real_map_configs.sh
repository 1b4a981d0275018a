# Sourced by tools/random_goals.sh and tools/bench_planning.sh: sets `maps` to the map scenarios
# they draw goals in. fr_078's licence is not stated: the map is read from ../shared/maps where it
# exists (never copied here), through a temporary copy of docs/examples/map_fr078.yaml naming it.
maps=(config/map_geb079.yaml config/factory_map.yaml config/map_power_plant.yaml)
if [ -f ../shared/maps/fr_078_tidyup.bt ]; then
  fr=$(mktemp --suffix=.yaml)
  trap 'rm -f "$fr"' EXIT
  sed "s#file: fr_078_tidyup.bt#file: $(cd ../shared/maps && pwd)/fr_078_tidyup.bt#" \
    docs/examples/map_fr078.yaml > "$fr"
  maps+=("$fr")
fi

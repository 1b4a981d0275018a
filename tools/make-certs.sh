#!/usr/bin/env bash
# Makes the DDS Security files of a fleet with the openssl CLI (src/service/README.md, "Security"):
#   tools/make-certs.sh OUT_DIR [--drones 1,2,3,4] [--clients operator] [--viewers NAME,...]
#                               [--prefix fleetmpc/] [--days 365] [--org fleetmpc]
# OUT_DIR gets
#   ca.crt ca.key            one CA: the identity CA and the permissions CA (the same key signs
#                            the identity certificates and the governance/permissions documents)
#   governance.xml/.p7s      encryption on everywhere, join access control, no unauthenticated peer
#   NAME.crt NAME.key NAME-permissions.xml/.p7s for every identity:
#     manager         publishes velocity_command, fleet_status, predicted_plan (and the ROS 2
#                     rt/*/cmd_vel); subscribes drone_state and drone_health in every drone
#                     partition (drone*), drone_target, operator_command (and rt/*/pose)
#     drone-D         publishes drone_state and drone_health in partition droneD only; subscribes
#                     velocity_command (a drone's driver or `fleetmpc bridge --drone D`)
#     sim             a simulator of all the --drones: drone_state in each of their partitions
#     mocap           `fleetmpc mocap`: drone_state and drone_health in each --drones partition;
#                     subscribes the ROS 2 poses rt/*/pose
#     pose-source     the motion-capture system's ROS 2 node: publishes rt/*/pose
#     client-NAME     (--clients) publishes drone_target, operator_command; subscribes
#                     fleet_status, predicted_plan, drone_health (partitions drone*)
#     client-NAME     (--viewers) subscribes fleet_status, predicted_plan, drone_health only
# Subject names are O=ORG,CN=NAME in the certificate and in the permissions grant alike. Keys are
# EC prime256v1 (the DDS Security builtin plugins accept RSA-2048 and EC prime256v1). The private
# keys are not encrypted: protect OUT_DIR (mode 700). An existing OUT_DIR's files are replaced.
set -euo pipefail

usage() {
  sed -n '2,4p' "$0" >&2
  exit 2
}

[ $# -ge 1 ] || usage
out=$1
shift
drones="1,2,3,4"
clients="operator"
viewers=""
prefix="fleetmpc/"
days=365
org="fleetmpc"
while [ $# -gt 0 ]; do
  case "$1" in
    --drones) drones=${2:?--drones needs a list}; shift 2 ;;
    --clients) clients=${2?--clients needs a list}; shift 2 ;;
    --viewers) viewers=${2?--viewers needs a list}; shift 2 ;;
    --prefix) prefix=${2?--prefix needs a value}; shift 2 ;;
    --days) days=${2:?--days needs a number}; shift 2 ;;
    --org) org=${2:?--org needs a name}; shift 2 ;;
    *) echo "make-certs.sh: unknown argument '$1'" >&2; usage ;;
  esac
done
command -v openssl > /dev/null || { echo "make-certs.sh: openssl not found" >&2; exit 1; }
[[ "$days" =~ ^[1-9][0-9]*$ ]] || { echo "make-certs.sh: --days: a positive integer" >&2; exit 2; }
IFS=, read -r -a drone_ids <<< "$drones"
for d in "${drone_ids[@]}"; do
  [[ "$d" =~ ^[0-9]+$ ]] || { echo "make-certs.sh: --drones: '$d' is not a drone id" >&2; exit 2; }
done
IFS=, read -r -a client_names <<< "$clients"
IFS=, read -r -a viewer_names <<< "$viewers"
for n in "${client_names[@]}" "${viewer_names[@]}"; do
  [[ "$n" =~ ^[A-Za-z0-9_-]+$ ]] || { echo "make-certs.sh: client name '$n'" >&2; exit 2; }
done

mkdir -p "$out"
chmod 700 "$out"
cd "$out"
umask 077

# Validity of the certificates and grants: from a day ago (clock skew) for --days days.
not_before=$(date -u -d '-1 day' +%Y-%m-%dT%H:%M:%S)
not_after=$(date -u -d "+$days days" +%Y-%m-%dT%H:%M:%S)
domains="<domains><id_range><min>0</min><max>230</max></id_range></domains>"

openssl ecparam -name prime256v1 -genkey -noout -out ca.key
openssl req -x509 -new -key ca.key -sha256 -days "$((days + 1))" -subj "/O=$org/CN=$org CA" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign,digitalSignature" \
  -out ca.crt 2> /dev/null

sign() {  # XML -> P7S: S/MIME, text mode, signed by the CA (what the builtin plugins verify)
  openssl smime -sign -text -in "$1.xml" -out "$1.p7s" -signer ca.crt -inkey ca.key
}

identity() {  # NAME: NAME.key, NAME.crt signed by the CA
  openssl ecparam -name prime256v1 -genkey -noout -out "$1.key"
  openssl req -new -key "$1.key" -sha256 -subj "/O=$org/CN=$1" -out "$1.csr"
  openssl x509 -req -in "$1.csr" -CA ca.crt -CAkey ca.key -sha256 -days "$days" \
    -set_serial "0x$(openssl rand -hex 8)" -out "$1.crt" 2> /dev/null
  rm -f "$1.csr"
}

topics() {  # NAME...: <topics> of the prefixed fleetmpc topics
  printf '<topics>'
  for t in "$@"; do printf '<topic>%s%s</topic>' "$prefix" "$t"; done
  printf '</topics>'
}
partitions() {  # NAME...
  printf '<partitions>'
  for p in "$@"; do printf '<partition>%s</partition>' "$p"; done
  printf '</partitions>'
}

permissions() {  # NAME RULES: NAME-permissions.xml/.p7s, one grant for O=ORG,CN=NAME
  cat > "$1-permissions.xml" << EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$1">
      <subject_name>O=$org,CN=$1</subject_name>
      <validity><not_before>$not_before</not_before><not_after>$not_after</not_after></validity>
$2
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
EOF
  sign "$1-permissions"
}

cat > governance.xml << EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      $domains
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
EOF
sign governance

# Rules of the default partition have no <partitions> (they match the default partition only).
manager_rules="      <allow_rule>$domains
        <publish>$(topics velocity_command fleet_status predicted_plan)</publish>
        <publish><topics><topic>rt/*/cmd_vel</topic></topics></publish>
        <subscribe>$(topics drone_state drone_health)$(partitions 'drone*')</subscribe>
        <subscribe>$(topics drone_target operator_command)</subscribe>
        <subscribe><topics><topic>rt/*/pose</topic></topics></subscribe>
      </allow_rule>"
identity manager
permissions manager "$manager_rules"

drone_rules() {  # ID...: state in the drones' partitions, commands read
  local parts=()
  for d in "$@"; do parts+=("drone$d"); done
  printf '      <allow_rule>%s\n' "$domains"
  printf '        <publish>%s%s</publish>\n' "$(topics drone_state drone_health)" \
    "$(partitions "${parts[@]}")"
  printf '        <subscribe>%s</subscribe>\n' "$(topics velocity_command)"
  printf '      </allow_rule>'
}
for d in "${drone_ids[@]}"; do
  identity "drone-$d"
  permissions "drone-$d" "$(drone_rules "$d")"
done
identity sim
permissions sim "$(drone_rules "${drone_ids[@]}")"
mocap_parts=()
for d in "${drone_ids[@]}"; do mocap_parts+=("drone$d"); done
identity mocap
permissions mocap "      <allow_rule>$domains
        <publish>$(topics drone_state drone_health)$(partitions "${mocap_parts[@]}")</publish>
        <subscribe><topics><topic>rt/*/pose</topic></topics></subscribe>
      </allow_rule>"
identity pose-source
permissions pose-source "      <allow_rule>$domains
        <publish><topics><topic>rt/*/pose</topic></topics></publish>
      </allow_rule>"

for n in "${client_names[@]}"; do
  identity "client-$n"
  permissions "client-$n" "      <allow_rule>$domains
        <publish>$(topics drone_target operator_command)</publish>
        <subscribe>$(topics fleet_status predicted_plan)</subscribe>
        <subscribe>$(topics drone_health)$(partitions 'drone*')</subscribe>
      </allow_rule>"
done
for n in "${viewer_names[@]}"; do
  identity "client-$n"
  permissions "client-$n" "      <allow_rule>$domains
        <subscribe>$(topics fleet_status predicted_plan)</subscribe>
        <subscribe>$(topics drone_health)$(partitions 'drone*')</subscribe>
      </allow_rule>"
done
chmod 600 ./*.key
chmod 644 ./*.crt ./*.xml ./*.p7s
echo "make-certs.sh: $(ls ./*.crt | wc -l) certificates (CA O=$org,CN=$org CA, valid" \
  "$days days) in $(pwd)"

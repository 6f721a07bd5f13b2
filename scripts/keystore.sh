#!/usr/bin/env bash
# An SROS2 keystore for the limbact graph, with openssl only (no ROS installation needed).
#
#   scripts/keystore.sh create KEYSTORE [--namespace NS]
#       a new CA (identity and permissions CA, EC prime256v1), the governance, and one enclave per
#       node of the graph under NS (default /elbow): plant_sim, torque_controller,
#       position_controller, diagnostic_controller, scenario, limbact_container, joint_driver;
#       and /observer (may only subscribe) and /tools (the ros2 CLI and rclpy: subscribe, and call
#       the parameter services). Refuses to overwrite an existing KEYSTORE.
#   scripts/keystore.sh enclave KEYSTORE ENCLAVE ROLE [--namespace NS] [--not-after YYYYMMDDHHMMSSZ]
#       one more enclave (e.g. /elbow/plant_sim2 with ROLE plant_sim) signed by KEYSTORE's CA;
#       --not-after gives its certificate another end of validity (the tests make an expired one).
#   scripts/keystore.sh roles
#       prints the roles and what each may publish and subscribe (DDS topic patterns).
#
# The layout is that of `ros2 security create_keystore` / `create_enclave`:
#   KEYSTORE/public/{ca,identity_ca,permissions_ca}.cert.pem   (the last two link to ca.cert.pem)
#   KEYSTORE/private/{ca,identity_ca,permissions_ca}.key.pem
#   KEYSTORE/enclaves/governance.{xml,p7s}
#   KEYSTORE/enclaves/<enclave>/{identity_ca.cert.pem, permissions_ca.cert.pem, governance.p7s}
#       (links to the public files) and cert.pem, key.pem, permissions.xml, permissions.p7s
# Point a node at it with ROS_SECURITY_KEYSTORE=KEYSTORE ROS_SECURITY_ENABLE=true
# ROS_SECURITY_STRATEGY=Enforce and `--ros-args --enclave /elbow/plant_sim` (docs/decisions/0022).
#
# Formats (what Debian's Cyclone DDS and rustdds both accept, /work/shared/design notes): keys as
# unencrypted PKCS#8, documents signed as S/MIME with a text/plain part (`smime -sign -text`), one
# RDN `CN=<enclave>` in each subject, governance domains 0-230.
set -euo pipefail

usage() { sed -n '2,26p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "keystore.sh: $*" >&2; exit 2; }
command -v openssl >/dev/null || die "needs openssl"

# ---- the topic table as grants: role -> DDS topic patterns (fnmatch; `*` also matches `/`)
# Every node: its own log, parameter events and graph entries, the diagnostics, /clock, and the
# services in its own namespace (parameters, lifecycle, reset: rq/<node>/...Request in, rr/... out).
common_pub="rt/rosout rt/parameter_events ros_discovery_info rt/diagnostics"
common_sub="ros_discovery_info rt/clock rt/parameter_events rt/*/estop"
# `~/` topics (state, transition_event) and the services of node $1
own_pub() { echo "rt/*$1/* rr/*$1/*Reply"; }
own_sub() { echo "rq/*$1/*Request"; }
plant_out="rt/*/joint_states rt/*/chamber_a/pressure rt/*/chamber_b/pressure rt/*/supply/pressure rt/*/hydraulic_state rt/*/interaction_torque rt/*/arm_state rt/clock"

# role -> "publish patterns|subscribe patterns"
grants() {
    local role=$1 node=${2##*/}
    case "$role" in
        plant_sim|joint_driver)
            echo "$common_pub $(own_pub "$node") $plant_out|$common_sub $(own_sub "$node") rt/*/valve_command" ;;
        torque_controller)
            echo "$common_pub $(own_pub "$node") rt/*/valve_command|$common_sub $(own_sub "$node") rt/*/joint_states rt/*/chamber_a/pressure rt/*/chamber_b/pressure rt/*/torque_reference" ;;
        position_controller)
            # valve_command only for mode seha_pi (the topic table); no other command
            echo "$common_pub $(own_pub "$node") rt/*/torque_reference rt/*/valve_command|$common_sub $(own_sub "$node") rt/*/joint_states rt/*/position_reference rt/*/torque_controller/state" ;;
        diagnostic_controller)
            echo "$common_pub $(own_pub "$node") rt/*/valve_command|$common_sub $(own_sub "$node") rt/*/joint_states rt/*/interaction_torque rt/*/diagnostic_command" ;;
        scenario)
            # references and diagnostic commands out; every topic in; a client of every node's services
            echo "$common_pub $(own_pub "$node") rt/*/torque_reference rt/*/position_reference rt/*/diagnostic_command rq/*Request|$common_sub $(own_sub "$node") rt/* rr/*Reply" ;;
        container)
            # the union of the nodes it hosts (plant, the three controllers, scenario)
            echo "$common_pub $(own_pub plant_sim) $(own_pub torque_controller) $(own_pub position_controller) $(own_pub diagnostic_controller) $(own_pub scenario) $(own_pub limbact_container) $plant_out rt/*/valve_command rt/*/torque_reference rt/*/position_reference rt/*/diagnostic_command rq/*Request|$common_sub rq/*Request rt/* rr/*Reply" ;;
        observer)
            # reads every topic; writes nothing but what any node must (log, parameter events,
            # graph, answers of its own parameter services)
            echo "rt/rosout rt/parameter_events ros_discovery_info rr/*$node/*Reply|rt/* ros_discovery_info rq/*$node/*Request" ;;
        tools)
            # `ros2 topic echo`, `ros2 param list/get/set`, rclpy scripts: reads every topic, calls services
            echo "rt/rosout rt/parameter_events ros_discovery_info rq/*Request rr/*Reply|rt/* ros_discovery_info rr/*Reply rq/*Request" ;;
        *) return 1 ;;
    esac
}
roles="plant_sim joint_driver torque_controller position_controller diagnostic_controller scenario container observer tools"

xml_topics() {
    local p
    for p in $1; do printf '            <topic>%s</topic>\n' "$p"; done
}

permissions_xml() {
    local enclave=$1 role=$2 g pub sub
    g=$(grants "$role" "$enclave") || die "unknown role '$role' (one of: $roles)"
    pub=${g%%|*}
    sub=${g#*|}
    cat <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
  xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$enclave">
      <subject_name>CN=$enclave</subject_name>
      <validity>
        <not_before>2024-01-01T00:00:00</not_before>
        <not_after>2036-01-01T00:00:00</not_after>
      </validity>
      <allow_rule>
        <domains>
          <id_range><min>0</min><max>230</max></id_range>
        </domains>
        <publish>
          <topics>
$(xml_topics "$pub")
          </topics>
        </publish>
        <subscribe>
          <topics>
$(xml_topics "$sub")
          </topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
EOF
}

# Discovery and liveliness encrypted; every topic under access control (join, read, write), its
# data authenticated participants only. The loop topics' data is encrypted only with
# LIMBACT_ENCRYPT_LOOP_TOPICS=1: rustdds 0.15.1 loses the per-endpoint key exchange (decision 0022:
# "Could not find a remote EndpointCryptoHandle", "Could not find decode key materials"), and the
# graph stops. No unauthenticated participant.
loop_topics="rt/*/joint_states rt/*/pressure rt/*/hydraulic_state rt/*/interaction_torque rt/*/arm_state rt/*/valve_command rt/*/torque_reference rt/*/position_reference rt/*/diagnostic_command rt/*/estop rt/*controller/state"
topic_rule() {
    cat <<EOF
        <topic_rule>
          <topic_expression>$1</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>NONE</metadata_protection_kind>
          <data_protection_kind>$2</data_protection_kind>
        </topic_rule>
EOF
}
governance_xml() {
    local t
    cat <<'EOF'
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
  xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id_range><min>0</min><max>230</max></id_range>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
EOF
    if [ "${LIMBACT_ENCRYPT_LOOP_TOPICS:-0}" = 1 ]; then
        for t in $loop_topics; do topic_rule "$t" ENCRYPT; done
    fi
    topic_rule "*" NONE
    cat <<'EOF'
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
EOF
}

# S/MIME, text/plain part, signed by the CA of keystore $1
smime_sign() {
    local ks=$1 in=$2 out=$3
    openssl smime -sign -text -in "$in" -out "$out" \
        -signer "$ks/public/permissions_ca.cert.pem" -inkey "$ks/private/permissions_ca.key.pem"
}

new_ca() {
    local ks=$1
    mkdir -p "$ks/public" "$ks/private" "$ks/enclaves"
    chmod 700 "$ks/private"
    openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:prime256v1 -out "$ks/private/ca.key.pem" 2>/dev/null
    openssl req -new -x509 -sha256 -days 3650 -key "$ks/private/ca.key.pem" -out "$ks/public/ca.cert.pem" \
        -subj "/CN=limbact_keystore_ca" -addext "basicConstraints=critical,CA:true"
    local f
    for f in identity_ca permissions_ca; do
        ln -sf ca.cert.pem "$ks/public/$f.cert.pem"
        ln -sf ca.key.pem "$ks/private/$f.key.pem"
    done
}

write_governance() {
    local ks=$1
    governance_xml >"$ks/enclaves/governance.xml"
    smime_sign "$ks" "$ks/enclaves/governance.xml" "$ks/enclaves/governance.p7s"
}

# enclave KEYSTORE NAME ROLE [NOT_AFTER]
make_enclave() {
    local ks=$1 name=$2 role=$3 not_after=${4:-}
    [[ "$name" == /* ]] || die "enclave '$name': must start with /"
    grants "$role" "$name" >/dev/null || die "unknown role '$role' (one of: $roles)"
    local dir="$ks/enclaves${name}" up tmp
    mkdir -p "$dir"
    # links relative to the enclave folder, as create_enclave makes them
    up=$(realpath --relative-to="$dir" "$ks")
    ln -sf "$up/public/identity_ca.cert.pem" "$dir/identity_ca.cert.pem"
    ln -sf "$up/public/permissions_ca.cert.pem" "$dir/permissions_ca.cert.pem"
    ln -sf "$up/enclaves/governance.p7s" "$dir/governance.p7s"
    openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:prime256v1 -out "$dir/key.pem" 2>/dev/null
    chmod 600 "$dir/key.pem"
    tmp=$(mktemp -d)
    # `openssl ca` is the one openssl command that sets both ends of validity
    cat >"$tmp/ca.cnf" <<EOF
[ca]
default_ca = ks
[ks]
database = $tmp/index.txt
new_certs_dir = $tmp
serial = $tmp/serial
default_md = sha256
policy = any
copy_extensions = none
unique_subject = no
[any]
commonName = supplied
[req]
distinguished_name = dn
prompt = no
[dn]
CN = $name
[ext]
basicConstraints = critical,CA:false
keyUsage = critical,digitalSignature
EOF
    : >"$tmp/index.txt"
    openssl rand -hex 16 >"$tmp/serial"
    openssl req -new -key "$dir/key.pem" -config "$tmp/ca.cnf" -out "$tmp/req.pem"
    local validity=(-days 3650)
    if [ -n "$not_after" ]; then
        validity=(-startdate 20200101000000Z -enddate "$not_after")
    fi
    openssl ca -batch -notext -config "$tmp/ca.cnf" -extensions ext -cert "$ks/public/identity_ca.cert.pem" \
        -keyfile "$ks/private/identity_ca.key.pem" "${validity[@]}" -in "$tmp/req.pem" -out "$dir/cert.pem" 2>/dev/null
    rm -rf "$tmp"
    permissions_xml "$name" "$role" >"$dir/permissions.xml"
    smime_sign "$ks" "$dir/permissions.xml" "$dir/permissions.p7s"
}

[ "$#" -ge 1 ] || { usage >&2; exit 2; }
cmd=$1
shift
case "$cmd" in
    -h|--help) usage; exit 0 ;;
    roles)
        for r in $roles; do
            g=$(grants "$r" "/NS/$r")
            printf '%s\n  publish:   %s\n  subscribe: %s\n' "$r" "${g%%|*}" "${g#*|}"
        done ;;
    create)
        [ "$#" -ge 1 ] || die "create needs a KEYSTORE folder"
        ks=$1; shift
        ns=/elbow
        while [ "$#" -gt 0 ]; do
            case "$1" in
                --namespace) [ "$#" -ge 2 ] || die "--namespace needs a value"; ns=$2; shift 2 ;;
                *) die "unknown option '$1'" ;;
            esac
        done
        [ ! -e "$ks" ] || die "'$ks' exists; remove it or choose another folder"
        ns=${ns%/}
        new_ca "$ks"
        write_governance "$ks"
        for n in plant_sim torque_controller position_controller diagnostic_controller scenario joint_driver; do
            make_enclave "$ks" "$ns/$n" "$n"
        done
        make_enclave "$ks" "$ns/limbact_container" container
        make_enclave "$ks" /observer observer
        make_enclave "$ks" /tools tools
        echo "keystore $ks: enclaves $(cd "$ks/enclaves" && find . -name cert.pem | sed 's|^\.||; s|/cert.pem$||' | sort | tr '\n' ' ')" ;;
    enclave)
        [ "$#" -ge 3 ] || die "enclave needs KEYSTORE ENCLAVE ROLE"
        ks=$1 name=$2 role=$3; shift 3
        not_after=""
        while [ "$#" -gt 0 ]; do
            case "$1" in
                --not-after) [ "$#" -ge 2 ] || die "--not-after needs a date"; not_after=$2; shift 2 ;;
                *) die "unknown option '$1'" ;;
            esac
        done
        [ -f "$ks/public/ca.cert.pem" ] || die "'$ks' is not a keystore (no public/ca.cert.pem)"
        make_enclave "$ks" "$name" "$role" "$not_after" ;;
    *) usage >&2; exit 2 ;;
esac

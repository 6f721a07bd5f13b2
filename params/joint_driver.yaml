# The reference rig's EtherCAT bus (docs/decisions/0009-ethercat-joint-driver.md), read by the
# `joint_driver` node and by the segment emulator (`limbact-sim ethercat`), so a dry run and the real
# rig use the same file. Another rig = another `bus` group; no code changes.
#
# Per slot (bus order = the order of `bus.slots`, position 0 first): identity (revision 0 = any),
# `rpdo` (outputs) / `tpdo` (inputs) as "PDO INDEX:SUB TYPE [SIGNAL]" in process-image order (gaps as
# bitN, declared like every unused entry), the sync manager of each direction when it is not the
# default ([2, 0x1000] outputs, [3, 0x1100] inputs), and each signal's scaling to SI in the
# ethercat_driver_ros2 convention (read: SI = factor·raw + offset; write: raw = factor·SI + offset).
/**/joint_driver:
  ros__parameters:
    interface: eth0              # the NIC the EtherCAT segment is on (read-only; override with -p)
    bus:
      slots: [coupler, valve_output, valve_enable, pressures, supply_spool, encoders]
      coupler:
        name: EK1100
        vendor_id: 0x00000002
        product_id: 0x044C2C52
        revision: 0
      valve_output:                # EL4132, 2×AO ±10 V 16 bit: ch1 servo-valve command
        name: EL4132
        vendor_id: 0x00000002
        product_id: 0x10243052
        revision: 0
        rpdo:
          - "0x1600 0x3001:0x01 int16 valve_command_v"
          - "0x1601 0x3002:0x01 int16"
        signals:
          valve_command_v: {factor: 3276.7, offset: 0.0}          # ±10 V = ±32767 counts
      valve_enable:                # EL2004, 4×DO 24 V: ch1 valve enable (in series with the e-stop chain)
        name: EL2004
        vendor_id: 0x00000002
        product_id: 0x07D43052
        revision: 0
        outputs_sm: [0, 0x0F00]
        rpdo:
          - "0x1600 0x7000:0x01 bool valve_enable"
          - "0x1601 0x7010:0x01 bool"
          - "0x1602 0x7020:0x01 bool"
          - "0x1603 0x7030:0x01 bool"
      pressures:                   # EL3102, 2×AI ±10 V 16 bit: 0–100 bar transducers on 0–10 V
        name: EL3102
        vendor_id: 0x00000002
        product_id: 0x0C1E3052
        revision: 0
        tpdo:
          - "0x1A00 0x3101:0x01 uint8"
          - "0x1A00 0x3101:0x02 int16 chamber_a_pa"
          - "0x1A01 0x3102:0x01 uint8"
          - "0x1A01 0x3102:0x02 int16 chamber_b_pa"
        signals:
          chamber_a_pa: {factor: 305.18509475997803, offset: 0.0}  # 1e7 Pa / 32767
          chamber_b_pa: {factor: 305.18509475997803, offset: 0.0}
      supply_spool:                # EL3102: ch1 supply transducer, ch2 the valve's spool position output
        name: EL3102
        vendor_id: 0x00000002
        product_id: 0x0C1E3052
        revision: 0
        tpdo:
          - "0x1A00 0x3101:0x01 uint8"
          - "0x1A00 0x3101:0x02 int16 supply_pa"
          - "0x1A01 0x3102:0x01 uint8"
          - "0x1A01 0x3102:0x02 int16 spool_m"
        signals:
          supply_pa: {factor: 305.18509475997803, offset: 0.0}
          spool_m: {factor: 1.5259254737998596e-8, offset: 0.0}     # ±10 V = ±0.5 mm
      encoders:                    # EL5002, 2×SSI: 16-bit absolute encoders, 32768 at q = 0
        name: EL5002
        vendor_id: 0x00000002
        product_id: 0x138A3052
        revision: 0
        tpdo:
          - "0x1A00 0x6000:0x01 bool"
          - "0x1A00 0x6000:0x02 bool"
          - "0x1A00 0x6000:0x03 bool"
          - "0x1A00 0x6000:0x04 bool"
          - "0x1A00 0x0000:0x00 bit9"
          - "0x1A00 0x6000:0x0E bool"
          - "0x1A00 0x6000:0x0F bool"
          - "0x1A00 0x6000:0x10 bool"
          - "0x1A00 0x6000:0x11 uint32 q_act_rad"
          - "0x1A01 0x6010:0x01 bool"
          - "0x1A01 0x6010:0x02 bool"
          - "0x1A01 0x6010:0x03 bool"
          - "0x1A01 0x6010:0x04 bool"
          - "0x1A01 0x0000:0x00 bit9"
          - "0x1A01 0x6010:0x0E bool"
          - "0x1A01 0x6010:0x0F bool"
          - "0x1A01 0x6010:0x10 bool"
          - "0x1A01 0x6010:0x11 uint32 q_load_rad"
        signals:
          q_act_rad: {factor: 9.587379924285257e-5, offset: -3.141592653589793}   # 2π/65536, −π
          q_load_rad: {factor: 9.587379924285257e-5, offset: -3.141592653589793}

# Shared by the scripts that count executed instructions under QEMU
# (measure-firmware.sh, measure-estimator.sh, measure-elementary.sh,
# measure-stm32f405.sh); source it, do not run it.

# ONE_INSN: QEMU's flags for one instruction per translation block, so that
# every `Trace` line of `-d exec,nochain` is one executed instruction. QEMU
# 7.2 spells it `-singlestep`, 8.1 and later `-accel tcg,one-insn-per-tb=on`.
read -r QMAJ QMIN < <(qemu-system-arm --version | awk 'NR==1 { split($4, v, "."); print v[1], v[2] }')
if [ "$QMAJ" -gt 8 ] || { [ "$QMAJ" -eq 8 ] && [ "$QMIN" -ge 1 ]; }; then
  ONE_INSN=(-accel tcg,one-insn-per-tb=on)
else
  ONE_INSN=(-singlestep)
fi

# count_regions LOG: the instructions executed between each call of
# marker_start and the next marker_end in the execution log LOG, one count
# per region on one line, in the order the regions ran.
count_regions() {
  awk '
    BEGIN { r = 0; inr = 0 }
    /^Trace/ {
      sym = $NF
      if (sym == "marker_start") { inr = 1; next }
      if (sym == "marker_end") { if (inr) { inr = 0; r++ } ; next }
      if (inr) n[r]++
    }
    END { for (i = 0; i < r; i++) printf "%s%d", (i ? " " : ""), n[i]; printf "\n" }
  ' "$1"
}

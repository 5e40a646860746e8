cd /work/main
start=$(date +%s.%N)
.venv/bin/boxstep train --mode guided --plan plans/box_step.npz --out /tmp/tts64/run --no-progress --config /tmp/tts64/config_overrides.json > /tmp/tts64/train.log 2>&1 &
pid=$!
while [ ! -d /tmp/tts64/run/checkpoints/start/0 ]; do sleep 0.5; if ! kill -0 $pid 2>/dev/null; then break; fi; done
ck=$(stat -c %.Y /tmp/tts64/run/checkpoints/start/0)
kill -INT $pid; wait $pid
python3 -c "print('to start checkpoint', $ck - $start)" | tee /tmp/tts64/tts.txt
.venv/bin/boxstep eval --run /tmp/tts64/run --checkpoint start --episodes 16 --json /tmp/tts64/eval_start.json > /tmp/tts64/eval.log 2>&1
echo done >> /tmp/tts64/tts.txt

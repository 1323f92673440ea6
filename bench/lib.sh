# Steps the bench/ pipelines share, sourced once `bin` (the folder of the release binaries) is
# set. Each is resumable: a finished step is kept, an interrupted one finished.

# Trains (or finishes) run $1 with the flags after it, unless it is trained.
train() {
    local run="$1"
    shift
    if [ -f "$run/eval.json" ]; then
        return
    elif [ -f "$run/train.json" ]; then
        "$bin/train" --resume --out "$run"
    else
        "$bin/train" "$@" --out "$run"
    fi
}

# Runs (or finishes) the DAgger run $1 with the flags after it; a finished run's resume
# finds every round done.
dagger() {
    local run="$1"
    shift
    if [ -f "$run/dagger.json" ]; then
        "$bin/dagger" --resume --out "$run"
    else
        "$bin/dagger" "$@" --out "$run"
    fi
}

# Prints field $2 of the JSON object in file $1.
json_field() {
    python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])' "$1" "$2"
}

# Copies run folder $1 to $2 unless $2 holds a DAgger run.
copy_run() {
    if [ ! -f "$2/dagger.json" ]; then
        mkdir -p "$(dirname "$2")"
        rm -rf "$2.tmp"
        cp -a "$1" "$2.tmp" && mv "$2.tmp" "$2"
    fi
}

# Extends the DAgger run $1 to $2 rounds, the added rounds on layouts of scene $3 (the flags
# after $3 added), or finishes an extension that was interrupted (dagger.json then holds $2
# rounds already).
extend_dagger() {
    local run="$1" rounds="$2" scene="$3"
    shift 3
    if [ "$(json_field "$run/dagger.json" rounds)" -lt "$rounds" ]; then
        "$bin/dagger" --resume --out "$run" --rounds "$rounds" --scene "$scene" "$@"
    else
        dagger "$run"
    fi
}

# The bundle pipeline's training of network $1 (bench/compare_networks.sh kestrel) with
# training seed $2 on the teacher's session $3: behaviour cloning $4 for 4500 iterations
# (a hidden layer of 256 but for the DNN, which has its own; the flags after $5 added), then
# the DAgger run $5 from it, rounds 1-2 on train.ron and 3-4 on train_fences.ron.
pipeline_train() {
    local model="$1" seed="$2" data="$3" bc="$4" run="$5" hidden=(--hidden 256)
    shift 5
    [ "$model" = dnn ] && hidden=()
    train "$bc" --model "$model" "${hidden[@]}" "$@" --seed "$seed" --iterations 4500 \
        --data "$data"
    pipeline_dagger "$model" "$seed" "$data" "$bc" "$run"
}

# The bundle pipeline's DAgger run $5 of network $1 from the behaviour cloning $4 on the
# teacher's session $3, training seed $2 (the flags after $5 added): rounds 1-2 on
# train.ron, 3-4 on train_fences.ron.
pipeline_dagger() {
    local model="$1" seed="$2" data="$3" bc="$4" run="$5"
    shift 5
    dagger "$run" --model "$model" --rounds 2 --minutes 15 --round-iterations 500 \
        --seed $((1000 * seed)) --bc-data "$data" --bc-model "$bc" "$@"
    extend_dagger "$run" 4 scenes/train_fences.ron
}

# Writes the third draw of the validation suites (generators from seed 5 000 600 000, named
# draw3_*) to WORK $1/draw3: where pipeline variants are compared (EVALUATION.md). Sets
# `suites`.
third_draw() {
    fresh_suites "$1/draw3" 5000600000 draw3
}

# Flies the students after $5 (`--policy SPEC` pairs, one per training seed of $5, arm $3)
# beside the pipeline's chosen rounds of the same seeds (WORK $1/rounds/fences-sS,
# bench/fence_rounds.sh; arm $4) on the third draw, into the `trials` run $2; prints per
# seed both arms and their difference (bench/seeds.py).
against_pipeline() {
    local work="$1" flight="$2" arm="$3" base="$4" seeds="$5" seed
    shift 5
    local students=("$@")
    for seed in $seeds; do
        students+=(--policy "3dcnn:$(json_field "$work/rounds/fences-s$seed/chosen.json" model)")
    done
    third_draw "$work"
    fly "$flight" "${students[@]}" "${suites[@]}"
    python3 bench/seeds.py "$flight" "$arm" "$base" "$seeds" "${students[@]}"
}

# Sets `chosen` to the `--policy` flags of the chosen rounds (chosen.json) of the 3D-CNN's
# DAgger runs $1-sS, one per training seed S of $2.
chosen_rounds() {
    local seed
    chosen=()
    for seed in $2; do
        chosen+=(--policy "3dcnn:$(json_field "$1-s$seed/chosen.json" model)")
    done
}

# Records $2 simulated minutes of the teacher (or of the pilot spec $3, e.g.
# `teacher:engage=18`) to $1 (layouts from seed 1000, the bundle pipeline's session), unless
# recorded.
record_teacher() {
    [ -f "$1/manifest.json" ] || "$bin/record" --headless --policy "${3:-teacher}" \
        --minutes "$2" --seed 1000 --out "$1"
}

# Records $2 simulated minutes of the person `$pilot` to $1 as a person would fly them (no
# recovery perturbations; layouts from seed 2000, the same for every study), unless recorded.
record_person() {
    [ -f "$1/manifest.json" ] || "$bin/record" --headless --policy "$pilot" --perturb-rate 0 \
        --minutes "$2" --seed 2000 --out "$1"
}

# Flies the `trials` run $1 with the flags after it, or finishes it.
fly() {
    local out="$1"
    shift
    if [ -f "$out/run.json" ]; then
        "$bin/trials" --headless --resume --out "$out"
    else
        "$bin/trials" --headless "$@" --out "$out"
    fi
}

# Writes to folder $1 a copy of every validation suite's generator whose layouts start at seed
# $2 instead of 5·10⁹, named $3_* (default fresh_*): layouts that no file holds and no choice
# has read. Sets `suites` to their --suite flags.
fresh_suites() {
    local dir="$1" seed="$2" name="${3:-fresh}" scene fresh
    mkdir -p "$dir"
    suites=()
    for scene in scenes/validation*.ron; do
        fresh="$dir/$(basename "$scene")"
        sed -E -e "s/seed: 5000000000,/seed: $seed,/" -e "s/name: \"validation/name: \"$name/" \
            "$scene" >"$fresh"
        grep -q "seed: $seed," "$fresh" || { echo "$scene: no seed 5000000000 to move" >&2; exit 1; }
        suites+=(--suite "$fresh")
    done
}

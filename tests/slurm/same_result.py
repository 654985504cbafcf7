"""same_result.py A.json B.json: exit 0 when the two lipbench JSON files are equal but for
"lipbench.command" (the command line each records; wherever a "lipbench" object holds one, e.g.
Table 1's provenance.lipbench.command), else print the first difference and exit 1.
The comparison is of the parsed values and, with the command removed from both, of the bytes:
lipbench writes its JSON with one fixed layout, so equal values in a different layout or key
order would be a difference too."""
import json
import sys


def pop_commands(j, found):
    """Removes "command" from every "lipbench" object in j (in document order), appending each to found."""
    if isinstance(j, dict):
        for k, v in j.items():
            if k == "lipbench" and isinstance(v, dict) and "command" in v:
                found.append(v.pop("command"))
            pop_commands(v, found)
    elif isinstance(j, list):
        for v in j:
            pop_commands(v, found)


def without_command(path):
    with open(path, "rb") as f:
        raw = f.read()
    j = json.loads(raw)
    commands = []
    pop_commands(j, commands)
    return j, raw, commands


def first_difference(a, b, where="$"):
    if type(a) is not type(b):
        return f"{where}: {type(a).__name__} vs {type(b).__name__}"
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{where}.{k}: only in {'second' if k not in a else 'first'}"
            d = first_difference(a[k], b[k], f"{where}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list):
        if len(a) != len(b):
            return f"{where}: {len(a)} vs {len(b)} elements"
        for i, (x, y) in enumerate(zip(a, b)):
            d = first_difference(x, y, f"{where}[{i}]")
            if d:
                return d
        return None
    return None if a == b else f"{where}: {a!r} vs {b!r}"


def main():
    a, raw_a, cmd_a = without_command(sys.argv[1])
    b, raw_b, cmd_b = without_command(sys.argv[2])
    d = first_difference(a, b)
    if d:
        print(f"{sys.argv[1]} and {sys.argv[2]} differ at {d}")
        return 1
    # The bytes, with each file's own command line replaced by the other's.
    if len(cmd_a) != len(cmd_b):
        print(f"{sys.argv[1]} records {len(cmd_a)} commands, {sys.argv[2]} {len(cmd_b)}")
        return 1
    for x, y in zip(cmd_a, cmd_b):
        raw_a = raw_a.replace(json.dumps(x, ensure_ascii=False).encode(), json.dumps(y, ensure_ascii=False).encode(), 1)
    if raw_a != raw_b:
        print(f"{sys.argv[1]} and {sys.argv[2]} hold the same values but differ in their bytes")
        return 1
    print(f"{sys.argv[1]} == {sys.argv[2]} (but for lipbench.command)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

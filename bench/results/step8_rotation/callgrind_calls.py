import re, sys
# Sums inclusive cost and call counts per callee from a callgrind out file (name compression aware).
names = {}
calls = {}
incl = {}
cur_cfn = None
with open(sys.argv[1]) as f:
    lines = f.read().splitlines()
i = 0
pat = re.compile(r'^cfn=\((\d+)\)(?: (.*))?$')
while i < len(lines):
    l = lines[i]
    m = pat.match(l)
    if m:
        fid = m.group(1)
        if m.group(2): names[fid] = m.group(2)
        cur_cfn = fid
    elif l.startswith('fn='):
        m2 = re.match(r'^fn=\((\d+)\)(?: (.*))?$', l)
        if m2 and m2.group(2): names[m2.group(1)] = m2.group(2)
    elif l.startswith('calls=') and cur_cfn is not None:
        n = int(l.split('=')[1].split()[0])
        cost = int(lines[i + 1].split()[1])
        calls[cur_cfn] = calls.get(cur_cfn, 0) + n
        incl[cur_cfn] = incl.get(cur_cfn, 0) + cost
        i += 1
    i += 1
for fid, n in calls.items():
    nm = names.get(fid, fid)
    for key in sys.argv[2:]:
        if key in nm:
            print(f"{key:40s} calls {n:8d} Ir {incl[fid]:12d} per call {incl[fid]/n:12.0f}")

# Angular coverage of the trunk cylinders by the points (12 sectors of 30 degrees; # = any
# point), to tell one-sided scans apart. Usage: python3 bench/trunk_coverage.py QSM.csv CLOUD.xyz
import csv, math, sys
rows=list(csv.DictReader(open(sys.argv[1])))
pts=[]
for l in open(sys.argv[2]):
    p=l.replace(',',' ').split()
    try: pts.append(tuple(float(v) for v in p[:3]))
    except: pass
trunk=[r for r in rows if r['branch']=='1']
for r in trunk[::max(1,len(trunk)//8)]:
    R=float(r['radius']); L=float(r['length']); s=[float(r['start_'+c]) for c in 'xyz']; a=[float(r['axis_'+c]) for c in 'xyz']
    u=[a[1],-a[0],0] if abs(a[2])<0.9 else [0,a[2],-a[1]]
    n=math.sqrt(sum(x*x for x in u)); u=[x/n for x in u]
    v=[a[1]*u[2]-a[2]*u[1], a[2]*u[0]-a[0]*u[2], a[0]*u[1]-a[1]*u[0]]
    bins=[0]*12; ds=[]
    for p in pts:
        d=[p[k]-s[k] for k in range(3)]
        t=sum(d[k]*a[k] for k in range(3))
        if t<0 or t>L: continue
        w=[d[k]-t*a[k] for k in range(3)]
        rr=math.sqrt(sum(x*x for x in w))
        if rr>2*R+0.1: continue
        ang=math.atan2(sum(w[k]*v[k] for k in range(3)), sum(w[k]*u[k] for k in range(3)))
        bins[int((ang+math.pi)/(2*math.pi)*12)%12]+=1; ds.append(rr)
    ds.sort()
    print('z %.2f R %.3f npts %d median dist %.3f  sectors %s'%(s[2],R,len(ds), ds[len(ds)//2] if ds else -1, ''.join('#' if b else '.' for b in bins)))

# Share of a cylinder table's lateral surface farther than 5 cm from any point, by category
# (bench/results/invented-surface.md). Usage: python3 bench/invented_surface.py QSM.csv CLOUD.xyz
import csv, math, sys, collections
qsm, cloud = sys.argv[1], sys.argv[2]
rows=list(csv.DictReader(open(qsm)))
pts=[]
for l in open(cloud):
    p=l.replace(',',' ').split()
    try: pts.append(tuple(float(v) for v in p[:3]))
    except: pass
# shift: qsm in cloud frame? compare bounds
print('pts', len(pts), 'qsm z range', min(float(r['start_z']) for r in rows), max(float(r['start_z']) for r in rows), 'cloud z', min(p[2] for p in pts), max(p[2] for p in pts))
G=0.05
grid=collections.defaultdict(list)
for p in pts: grid[(int(math.floor(p[0]/G)),int(math.floor(p[1]/G)),int(math.floor(p[2]/G)))].append(p)
def near(q, tol=0.05):
    k=(int(math.floor(q[0]/G)),int(math.floor(q[1]/G)),int(math.floor(q[2]/G)))
    for dx in (-1,0,1):
        for dy in (-1,0,1):
            for dz in (-1,0,1):
                for p in grid.get((k[0]+dx,k[1]+dy,k[2]+dz),()):
                    if (p[0]-q[0])**2+(p[1]-q[1])**2+(p[2]-q[2])**2 < tol*tol: return True
    return False
cat=collections.defaultdict(lambda:[0.0,0.0])
axis={True:[0.0,0.0], False:[0.0,0.0]}
for r in rows:
    R=float(r['radius']); L=float(r['length']); s=[float(r['start_'+c]) for c in 'xyz']; a=[float(r['axis_'+c]) for c in 'xyz']
    # basis
    u=[a[1],-a[0],0] if abs(a[2])<0.9 else [0,a[2],-a[1]]
    n=math.sqrt(sum(x*x for x in u)); u=[x/n for x in u]
    v=[a[1]*u[2]-a[2]*u[1], a[2]*u[0]-a[0]*u[2], a[0]*u[1]-a[1]*u[0]]
    far=0; tot=0
    for i in range(4):
        t=(i+0.5)/4*L
        for j in range(8):
            ph=j*2*math.pi/8
            q=[s[k]+t*a[k]+R*(math.cos(ph)*u[k]+math.sin(ph)*v[k]) for k in range(3)]
            tot+=1; far+= 0 if near(q) else 1
    area=2*math.pi*R*L
    key=('added' if r['added']=='1' else 'fit')+(' r>=5cm' if R>=0.05 else ' r<5cm') + ' ord%s'%min(int(r['branch_order']),2)
    cat[key][0]+=area; cat[key][1]+=area*far/tot
    # Where the cylinder's own axis (mid-length) has no point within 5 cm: a tube through empty
    # space or amid foliage, whatever its radius.
    mid=[s[k]+0.5*L*a[k] for k in range(3)]
    axis[near(mid)][0]+=area; axis[near(mid)][1]+=area*far/tot
tA=sum(v[0] for v in cat.values()); tF=sum(v[1] for v in cat.values())
print('total area %.2f invented %.2f (%.1f%%)'%(tA,tF,100*tF/tA))
for k in sorted(cat): print('%-22s area %.2f invented %.2f'%(k,cat[k][0],cat[k][1]))
for k,name in ((True,'axis within 5 cm of a point'),(False,'axis farther than 5 cm')):
    print('%-30s area %.2f invented %.2f'%(name,axis[k][0],axis[k][1]))

#!/usr/bin/env python3
# Per BROAD trial, over the moving rows: mean gyro rate (deg/s), peak axis rate, the share of
# rows with an axis beyond 500 deg/s (what saturate:500 clips), the rms of |a|/9.81 - 1 (linear
# acceleration), the rms of the field norm relative to the first rest phase, and the mean angle
# of the body-frame field direction from its mean (how much the frames see the field turn).
# Standard library only; reads ../shared/data/broad (BROAD, CC BY 4.0, see the README).
# Run from the repository root: python3 docs/broad_motion_stats.py
import gzip,csv,math,sys,glob,os
for path in sorted(glob.glob('../shared/data/broad/*.csv.gz')):
    rows=csv.reader(gzip.open(path,'rt')); h=next(rows)
    n=0; clip=0; sw=0; sa=0; mags=[]; rest_norm=[]; accs=0; gmax=0; 
    mdir=[0,0,0]; mlist=[]
    for r in rows:
        v=[float(x) for x in r[:10]]; mv=r[14]=='1'
        g=v[1:4]; a=v[4:7]; m=v[7:10]
        mn=math.sqrt(sum(x*x for x in m))
        if not mv:
            if len(rest_norm)<2000: rest_norm.append(mn)
            continue
        n+=1
        gd=[abs(x)*180/math.pi for x in g]
        if max(gd)>500: clip+=1
        gmax=max(gmax,max(gd))
        sw+=math.sqrt(sum(x*x for x in gd))
        an=math.sqrt(sum(x*x for x in a)); sa+=(an/9.81-1)**2
        mags.append(mn)
        if n%10==0: mlist.append([x/mn for x in m])
    ref=sorted(rest_norm)[len(rest_norm)//2]
    fn=math.sqrt(sum((x/ref-1)**2 for x in mags)/len(mags))
    # spread of body-frame field direction: mean angle from mean direction
    mean=[sum(u[i] for u in mlist)/len(mlist) for i in range(3)]; mm=math.sqrt(sum(x*x for x in mean)); mean=[x/mm for x in mean]
    spread=sum(math.degrees(math.acos(max(-1,min(1,sum(u[i]*mean[i] for i in range(3)))))) for u in mlist)/len(mlist)
    print(f"{os.path.basename(path)[:40]:40s} rate {sw/n:6.1f} dps max {gmax:6.0f} clip500 {100*clip/n:5.2f}% acc-dev {100*math.sqrt(sa/n):5.1f}% field-dev {100*fn:5.1f}% magdir-spread {spread:5.1f} deg")

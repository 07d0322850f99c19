#!/usr/bin/env python3
"""Writes a large flat glTF for measuring the import: `grid N` (an indexed
N x N quad grid, MikkTSpace tangents) or `fan N` (a non-indexed fan of N
triangles on one apex), as OUT.gltf + OUT.bin, and OUT.toml, a pom scene
on it. Usage: scripts/gltf_stress.py grid|fan N OUT (then
`/usr/bin/time -v asperity render OUT.toml --dry-run`)."""
import array, json, math, os, sys
def grid(n, out):
    side=n+1
    pos=array.array('f'); nor=array.array('f'); uv=array.array('f'); idx=array.array('I')
    for j in range(side):
        for i in range(side):
            s,t=i/n,j/n
            pos.extend(((s-0.5)*2,0.0,(t-0.5)*2)); nor.extend((0,1,0)); uv.extend((s,t))
    for j in range(n):
        for i in range(n):
            a=j*side+i; b=a+1; d=a+side; c=d+1
            idx.extend((a,d,c,a,c,b))
    write(out,'grid',pos,nor,uv,idx)
def fan(seg,out):
    pos=array.array('f'); nor=array.array('f'); uv=array.array('f')
    for k in range(seg):
        for p in ((0.0,0.0,0.0),(math.cos(2*math.pi*((k+1)%seg)/seg),0.0,math.sin(2*math.pi*((k+1)%seg)/seg)),(math.cos(2*math.pi*k/seg),0.0,math.sin(2*math.pi*k/seg))):
            pos.extend(p); nor.extend((0,1,0)); uv.extend((0.5+p[0]/2,0.5+p[2]/2))
    write(out,'fan',pos,nor,uv,None)
def write(out,name,pos,nor,uv,idx):
    b=pos.tobytes()+nor.tobytes()+uv.tobytes()+(idx.tobytes() if idx is not None else b'')
    v=len(pos)//3; P=12*v
    views=[{"buffer":0,"byteOffset":0,"byteLength":P},{"buffer":0,"byteOffset":P,"byteLength":P},{"buffer":0,"byteOffset":2*P,"byteLength":8*v}]
    acc=[{"bufferView":0,"componentType":5126,"count":v,"type":"VEC3","min":[-1,0,-1],"max":[1,0,1]},{"bufferView":1,"componentType":5126,"count":v,"type":"VEC3"},{"bufferView":2,"componentType":5126,"count":v,"type":"VEC2"}]
    prim={"attributes":{"POSITION":0,"NORMAL":1,"TEXCOORD_0":2},"mode":4}
    if idx is not None:
        views.append({"buffer":0,"byteOffset":32*v,"byteLength":4*len(idx)}); acc.append({"bufferView":3,"componentType":5125,"count":len(idx),"type":"SCALAR"}); prim["indices"]=3
    doc={"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0,"name":name}],"meshes":[{"name":name,"primitives":[prim]}],"accessors":acc,"bufferViews":views,"buffers":[{"uri":os.path.basename(out)+".bin","byteLength":len(b)}]}
    open(out+".bin","wb").write(b); open(out+".gltf","w").write(json.dumps(doc))
    scene=f'''[image]
size = [64, 64]
[camera]
kind = "orbit"
elevation_deg = 40
azimuth_deg = 30
distance = 3.0
fov_deg = 45
[[lights]]
kind = "directional"
direction = [-0.4, 0.8, 0.4]
[materials.m]
technique = "pom"
albedo = [0.55, 0.52, 0.48]
height = {{ kind = "cobblestones", size = 128, seed = 7, cells = 8 }}
height_scale = 0.05
z0 = 1.0
[[objects]]
name = "mesh"
surface = {{ kind = "gltf", path = "{os.path.basename(out)}.gltf", mesh = "{name}" }}
material = "m"
'''
    open(out+".toml","w").write(scene)
    print(out, "vertices", v, "triangles", (len(idx)//3 if idx is not None else v//3))
kind,n,out=sys.argv[1],int(sys.argv[2]),sys.argv[3]
{'grid':grid,'fan':fan}[kind](n,out)
